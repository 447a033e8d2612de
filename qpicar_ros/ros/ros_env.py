"""Keep DDS on this machine and give each run its own ROS domain.

Every script and test calls `localhost_only()`; a run that needs a domain
nobody else uses on this machine takes one with `claim_domain_id()`, which
holds an exclusive lock file until the process ends.
"""
import fcntl
import os
import tempfile

# Domains whose ports stay valid with Fast DDS on localhost (REP 2005 ranges).
_FIRST_DOMAIN, _LAST_DOMAIN = 1, 101
_held_locks: list = []


def localhost_only(env: dict | None = None) -> dict:
    """Set ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST in `env` (default: this process)."""
    env = os.environ if env is None else env
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated in Jazzy; the range above replaces it
    return env


def other_hosts_reachable(env: dict | None = None) -> bool:
    """Whether DDS may discover participants on other hosts: not with ROS_AUTOMATIC_DISCOVERY_RANGE LOCALHOST or
    OFF (or the deprecated ROS_LOCALHOST_ONLY=1), unless ROS_STATIC_PEERS names some."""
    env = os.environ if env is None else env
    if env.get("ROS_STATIC_PEERS", "").strip():
        return True
    local = env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "").upper() in ("LOCALHOST", "OFF") \
        or env.get("ROS_LOCALHOST_ONLY") == "1"
    return not local


def claim_domain_id() -> int:
    """Return a ROS domain id no other process on this machine holds, and hold it."""
    lock_dir = os.path.join(tempfile.gettempdir(), "qpicar_ros_domains")
    os.makedirs(lock_dir, exist_ok=True)
    for domain in range(_FIRST_DOMAIN, _LAST_DOMAIN + 1):
        f = open(os.path.join(lock_dir, f"{domain}.lock"), "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _held_locks.append(f)
        return domain
    raise RuntimeError(f"every ROS domain {_FIRST_DOMAIN}..{_LAST_DOMAIN} is in use on this machine")


def isolated_env(env: dict | None = None) -> dict:
    """A copy of `env` (default: os.environ) on localhost with a freshly claimed domain."""
    env = localhost_only(dict(os.environ if env is None else env))
    env["ROS_DOMAIN_ID"] = str(claim_domain_id())
    return env
