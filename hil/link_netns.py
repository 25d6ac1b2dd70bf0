"""Optional netns + veth mode of the link (issue 4): the station in its own network namespace,
joined to the vehicle's namespace only by a veth pair, with the tether emulator in the path.

    vehicle namespace (this one)                       station namespace (StationNetns)
      world + vehicle (CAN on lo)                        station session
      vehicle Zenoh listens on 127.0.0.1 only            connects to tcp/<veth_v>:<tether port>
      tether: listens on <veth_v>:P -> 127.0.0.1:V  <--veth-->  <veth_s>

The vehicle's endpoint is bound to this namespace's loopback, which the station's namespace cannot
reach: the tether is the only way in.  Needs root (CAP_NET_ADMIN) and is refused outside a private
network namespace, so it never touches the host's interfaces (run it under `unshare --net`).
"""

from __future__ import annotations

import os
import subprocess
import time
import uuid
from collections.abc import Sequence

from drivers import netns
from hil.errors import SnorkelError


class StationNetns:
    """A network namespace for the station, held by a sleeping process, joined by a veth pair."""

    def __init__(self, veth_v: str = "10.77.0.1", veth_s: str = "10.77.0.2", prefix: int = 30) -> None:
        if not netns.in_private_netns():
            raise SnorkelError(
                "netns+veth link mode: run inside a private network namespace (unshare --net), it creates interfaces"
            )
        if os.geteuid() != 0:
            raise SnorkelError("netns+veth link mode needs root (CAP_NET_ADMIN) to create the veth pair")
        self.veth_v, self.veth_s = veth_v, veth_s
        tag = uuid.uuid4().hex[:6]
        self.if_v, self.if_s = f"snkv{tag}", f"snks{tag}"
        self._holder = subprocess.Popen(["unshare", "--net", "--", "sleep", "infinity"])
        self.pid = self._holder.pid
        try:
            self._wait_own_netns()
            self._ip("link", "add", self.if_v, "type", "veth", "peer", "name", self.if_s, "netns", str(self.pid))
            self._ip("addr", "add", f"{veth_v}/{prefix}", "dev", self.if_v)
            self._ip("link", "set", self.if_v, "up")
            self._ip("link", "set", "lo", "up", inside=True)
            self._ip("addr", "add", f"{veth_s}/{prefix}", "dev", self.if_s, inside=True)
            self._ip("link", "set", self.if_s, "up", inside=True)
        except BaseException:
            self.close()
            raise

    def _wait_own_netns(self) -> None:
        mine = os.readlink("/proc/self/ns/net")
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline:
            try:
                if os.readlink(f"/proc/{self.pid}/ns/net") != mine:
                    return
            except OSError:
                pass
            time.sleep(0.01)
        raise SnorkelError("netns+veth: the station namespace did not come up")

    def _ip(self, *args: str, inside: bool = False) -> None:
        cmd = (["nsenter", "-t", str(self.pid), "-n", "--"] if inside else []) + ["ip", *args]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise SnorkelError(f"netns+veth: `{' '.join(cmd)}` failed: {r.stderr.strip()}")

    def command(self, cmd: Sequence[str]) -> list[str]:
        """``cmd`` wrapped to run in the station's namespace."""
        return ["nsenter", "-t", str(self.pid), "-n", "--", *cmd]

    def close(self) -> None:
        subprocess.run(["ip", "link", "del", self.if_v], capture_output=True)
        if self._holder.poll() is None:
            self._holder.terminate()
            try:
                self._holder.wait(5)
            except subprocess.TimeoutExpired:
                self._holder.kill()

    def __enter__(self) -> StationNetns:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()
