"""Object assets: meshes, CoACD collision hulls, MJCF object files, BPS shape codes.

    build_objects(meshes, out_dir, cache_dir, cfg)   every object, in a process pool
    add_object(spec, asset_dir, pos, quat)           put a built object into an MjSpec scene
"""
