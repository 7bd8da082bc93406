"""The base layer: the plumbing that the simulator and the controller both stand on.

Nothing here imports mujoco, gymnasium or any other module of the project (the rule
``test/test_layers.py`` holds), and nothing here knows the rover:

- ``typed_config``: the one configuration idiom (typed dataclasses, one loader, one error);
- ``cli``: one-line user errors (``UserError``) and the console scripts' wrapper;
- ``atomic_write``: write-then-rename for files and directories;
- ``process_signals``: SIGINT/SIGTERM handlers and dying with the parent process;
- ``resources``: where ``config/`` and ``urdf/`` live (checkout, pip or colcon install);
- ``node_parameters`` and ``ros_parameters``: a node's parameter schema and its declaration;
- ``node_runner`` and ``spin``: how a node process starts, spins and stops.
"""
