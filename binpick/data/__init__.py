"""Frame loaders (Siléane, captures), the RealSense capture script and image I/O."""
