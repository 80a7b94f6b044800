"""Run inside a private network namespace: node on 0.0.0.0, print what a client is offered.

Usage: foxglove_netns_probe.py <sim command, JSON list> <allow_remote_control 0|1> <log path>.
The command is the kit's ``find_executable('sim')``; the node is started with the kit's
``Child`` (process group, SIGTERM if this process dies) in this process's environment (the
test's domain).  Prints one JSON line {"capabilities": [...], "channels": n}.
"""

import json
import os
import signal
import socket
import sys
import time

from foxglove_client import WsClient
from gear_dyn_ros.testing.processes import Child


def main() -> None:
    command, remote, log_path = json.loads(sys.argv[1]), sys.argv[2] == '1', sys.argv[3]
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    os.environ.setdefault('ROS_STATIC_PEERS', '127.0.0.1')
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        port = s.getsockname()[1]
    child = Child(command + ['--ros-args', '-p', f'foxglove_port:={port}',
                             '-p', 'foxglove_host:=0.0.0.0',
                             '-p', f'foxglove_allow_remote_control:={str(remote).lower()}'],
                  os.environ, log_path)
    proc = child.proc
    try:
        end = time.monotonic() + 240
        while True:
            try:
                client = WsClient(f'ws://127.0.0.1:{port}')
                break
            except OSError:
                if time.monotonic() > end or proc.poll() is not None:
                    raise
                time.sleep(0.2)
        client.wait(lambda: len(client.channels) > 5, 10)
        time.sleep(0.5)
        info = {'capabilities': client.server_info.get('capabilities', []),
                'channels': len(client.channels)}
        client.close()
    finally:
        try:
            proc.send_signal(signal.SIGINT)
            proc.wait(30)               # a node that ignores SIGINT fails the probe
        finally:
            child.stop()                # what is left (the kill of a hang), the log file
    print(json.dumps(info))


if __name__ == '__main__':
    main()
