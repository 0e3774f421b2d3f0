"""The simulated robot's navigation stack: maps, mapping (2D SLAM) and localization.

The real robot runs its own nodes for these endpoints; a simulated robot needs them too,
so they live here, beside the sim backend, as providers of section 4's services and of
``/feedback/chassis_pose``, ``/map`` and ``/tf``. One concept per module: the map folder
(:mod:`.map_store`), the log-odds grid (:mod:`.occupancy_grid`), the distance field
(:mod:`.distance_field`), the scan matcher (:mod:`.scan_matcher`), the pose graph
(:mod:`.pose_graph`), SLAM (:mod:`.slam`), the particle filter
(:mod:`.particle_filter`), odometry with the gyro (:mod:`.odometry`) and the estimators'
driver (:mod:`.engine`). See docs/navigation.md.
"""
