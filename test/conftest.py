"""Test-wide settings: loopback-only DDS and a domain of our own, before anything imports rclpy."""
import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', '42')
os.environ.setdefault('MUJOCO_GL', 'egl')
