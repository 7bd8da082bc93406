"""Tools on top of the three cores: the commands that must know both the simulator and a
controller, and the measurements of the product.

- ``record`` (``lowg-record``): run a genome headless, write a rosbag2 bag of the gait;
- ``render`` (``lowg-render``): a video of a gait, from a genome or from a bag;
- ``bench`` (``lowg-bench``): batched throughput against the physics limit, and the
  policy step's cost against the physics it drives;
- ``epoch_bench``: one thesis epoch's wall time, extrapolated from a few generations;
- ``physics_timing``, ``policy_timing``: the timers these benchmarks measure with, through
  the public APIs of the vector env and the policies.

Importing this package imports nothing; each module imports what it needs.
The executables keep their ROS package: ``ros2 run lowg_rover_sim bench|record|render``.
"""
