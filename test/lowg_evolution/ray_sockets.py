"""What the Ray tests inspect: the sockets a process has bound (listening TCP, and UDP),
and whether an address is loopback (``lowg_evolution.ray_cluster.is_loopback``)."""
import socket

import psutil  # Ray's own copy: import this module after ray

from lowg_evolution.ray_cluster import is_loopback

__all__ = ['bound', 'is_loopback', 'outside_loopback']


def bound(process) -> list:
    """The listening TCP and the UDP sockets of ``process`` ([] once it is gone)."""
    try:
        return [c for c in process.net_connections('inet') if c.status == psutil.CONN_LISTEN
                or c.type == socket.SOCK_DGRAM]
    except psutil.Error:
        return []


def outside_loopback(named_ips) -> list:
    """The (name, ip) pairs whose ip is not loopback."""
    return [(name, ip) for name, ip in named_ips if not is_loopback(ip.split('%')[0])]
