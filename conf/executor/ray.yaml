# The masks stage proposes on a Ray cluster: the geometric backend as plain tasks (one CPU
# each), the SAM backends on actors that each load the model once and take frames (one per
# GPU by default). Frames travel to the workers through Ray's object store and the records
# back, so workers need no shared filesystem; the stage's process writes every cache file.
# Not a tracked param: it changes no result (conf/executor/serial.yaml says why).
# docs/executors.md has a worked example for a cluster with GPUs.
kind: ray
address: null  # cluster to join ("auto": the one `ray start` began on this machine; "ray://head:10001" needs
               # `pip install 'ray[client]'`, which binpick[ray] does not install); null = start a local one
num_cpus: null  # CPUs of the local cluster; null = all cores (ignored when `address` is set)
max_retries: 3  # resubmissions of a frame whose worker process or node was lost; then that frame fails
gpus_per_actor: 1  # SAM backends: GPUs each model actor holds (1 = one actor per GPU); 0 = actors on CPUs
actors: null  # SAM backends: model actors; null = the cluster's GPUs / gpus_per_actor (its CPUs when 0)
