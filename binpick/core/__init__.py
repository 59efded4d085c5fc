"""What every stage shares: the frame type, the one error type, the configuration schema and
its composition, output paths, depth helpers and the evaluation metrics. Imports nothing
else of the package."""
