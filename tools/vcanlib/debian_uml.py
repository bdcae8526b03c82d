"""Prepare a user-mode Linux kernel that has SocketCAN, from Debian's packages, into a cache.

Why each step (docs/design/realtime.md, "The vcan guest"):
- bookworm's and trixie's ``user-mode-linux`` die at boot on this CPU ("ptrace set fp regs
  failed"), so the package comes from testing, or unstable where testing has none or its
  kernel does not boot;
- that build needs a newer glibc than the host's, so the ``libc6`` of the same suite is
  unpacked beside it and ``patchelf`` points linux.uml's interpreter and rpath at it;
- packages are fetched with ``apt-get download`` through a private sources list, lists
  directory, status file and cache, so the system's apt configuration and lists stay untouched;
- the result (the patched kernel, its libc and the four CAN modules) is kept under
  ``${XDG_CACHE_HOME:-~/.cache}/enps-hil/uml`` and described by ``kernel.json``; later runs read
  that file and download nothing.
"""

from __future__ import annotations

import dataclasses
import fcntl
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Callable, Iterator

#: The Debian suites tried for ``user-mode-linux``, in order.
SUITES = ("testing", "unstable")
#: Modules loaded into the guest, in dependency order (vcan needs can-dev, can-raw needs can).
MODULES = (
    "kernel/net/can/can.ko",
    "kernel/net/can/can-raw.ko",
    "kernel/drivers/net/can/dev/can-dev.ko",
    "kernel/drivers/net/can/vcan.ko",
)
DEFAULT_KEYRING = "/usr/share/keyrings/debian-archive-keyring.gpg"
# A Debian release codename or alias as a bare suite: "bookworm" yes, "bookworm-security" no.
_PLAIN_SUITE = re.compile(r"^[a-z]+$")


class PrepareError(RuntimeError):
    """The UML kernel cannot be prepared here (message says what is missing)."""


@dataclasses.dataclass(frozen=True)
class UmlKernel:
    """A prepared user-mode Linux kernel: the runnable binary and its CAN modules."""

    binary: Path
    modules: tuple[Path, ...]
    release: str  # the guest's `uname -r`
    package: str  # "user-mode-linux <version> (<suite>)"

    def to_json(self) -> str:
        data = dataclasses.asdict(self)
        data["binary"] = str(self.binary)
        data["modules"] = [str(m) for m in self.modules]
        return json.dumps(data, indent=1)

    @classmethod
    def from_json(cls, text: str) -> "UmlKernel":
        data = json.loads(text)
        return cls(Path(data["binary"]), tuple(Path(m) for m in data["modules"]),
                   data["release"], data["package"])


def cache_dir() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "enps-hil" / "uml"


def cached_kernel(cache: Path | None = None) -> UmlKernel | None:
    """The kernel a previous run prepared, if its files are all still there."""
    stamp = (cache or cache_dir()) / "kernel.json"
    try:
        kernel = UmlKernel.from_json(stamp.read_text())
    except (OSError, ValueError, KeyError):
        return None
    if kernel.binary.is_file() and all(m.is_file() for m in kernel.modules):
        return kernel
    return None


# --- the Debian mirror this machine's apt already uses ---------------------------------------

def _sources_entries(etc: Path) -> Iterator[dict[str, list[str]]]:
    """Every enabled `deb` entry of the system's sources, as deb822-style fields."""
    one_line = [etc / "sources.list", *sorted((etc / "sources.list.d").glob("*.list"))]
    for path in one_line:
        try:
            lines = path.read_text().splitlines()
        except OSError:
            continue
        for line in lines:
            line = line.split("#", 1)[0].strip()
            opts = re.search(r"\[([^\]]*)\]", line)
            words = re.sub(r"\[[^\]]*\]", " ", line).split()
            if len(words) >= 3 and words[0] == "deb":
                entry = {"URIs": [words[1]], "Suites": [words[2]]}
                for opt in (opts.group(1).split() if opts else []):
                    key, _, value = opt.partition("=")
                    if key == "signed-by":
                        entry["Signed-By"] = [value]
                yield entry
    for path in sorted((etc / "sources.list.d").glob("*.sources")):
        try:
            text = path.read_text()
        except OSError:
            continue
        for block in re.split(r"\n\s*\n", text):
            entry: dict[str, list[str]] = {}
            key = None
            for line in block.splitlines():
                if line.startswith("#") or not line.strip():
                    continue
                if line[0].isspace() and key:  # continuation (an inline key block)
                    entry[key].append(line.strip())
                    continue
                key, _, value = line.partition(":")
                entry[key.strip()] = value.split()
            if "deb" in entry.get("Types", []) and entry.get("Enabled", ["yes"]) != ["no"]:
                yield entry


def debian_mirror(etc: Path = Path("/etc/apt")) -> tuple[str, str | None]:
    """(archive URI, keyring path or None) of the Debian main archive apt is configured with.

    ``ENPS_DEBIAN_MIRROR`` overrides the URI (for machines whose apt points elsewhere).
    """
    override = os.environ.get("ENPS_DEBIAN_MIRROR")
    keyring = DEFAULT_KEYRING if os.path.exists(DEFAULT_KEYRING) else None
    if override:
        return override.rstrip("/"), keyring
    for entry in _sources_entries(etc):
        uris = [u for u in entry.get("URIs", []) if "security" not in u]
        suites = [s for s in entry.get("Suites", []) if _PLAIN_SUITE.match(s)]
        if not uris or not suites or not uris[0].rstrip("/").endswith("/debian"):
            continue
        signed = entry.get("Signed-By", [])
        path = signed[0] if len(signed) == 1 and signed[0].startswith("/") else keyring
        return uris[0].rstrip("/"), path
    raise PrepareError(
        f"no Debian archive found in {etc}/sources.list(.d); set ENPS_DEBIAN_MIRROR to one")


# --- private apt -------------------------------------------------------------------------------

class PrivateApt:
    """apt-get with its own sources list, lists, status file and cache under ``root``."""

    def __init__(self, root: Path, mirror: str, keyring: str | None):
        self.root = root
        for sub in ("lists/partial", "cache/archives/partial"):
            (root / sub).mkdir(parents=True, exist_ok=True)
        signed = f" [signed-by={keyring}]" if keyring else ""
        (root / "sources.list").write_text(
            "".join(f"deb{signed} {mirror} {suite} main\n" for suite in SUITES))
        (root / "status").touch()
        self.options = [
            "-o", f"Dir::Etc::sourcelist={root / 'sources.list'}",
            "-o", "Dir::Etc::sourceparts=-",
            "-o", f"Dir::Etc::preferences={root / 'preferences'}",
            "-o", "Dir::Etc::preferencesparts=-",
            "-o", f"Dir::State={root}",
            "-o", f"Dir::State::Lists={root / 'lists'}",
            "-o", f"Dir::State::status={root / 'status'}",
            "-o", f"Dir::Cache={root / 'cache'}",
            "-o", "Acquire::Languages=none",
        ]
        if os.geteuid() == 0:  # as root apt drops to _apt, which cannot write our directories
            self.options += ["-o", "APT::Sandbox::User=root"]

    def _run(self, tool: str, *args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
        return subprocess.run([tool, *self.options, *args], cwd=cwd, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT)

    def update(self) -> None:
        done = self._run("apt-get", "-q", "update")
        if done.returncode:
            raise PrepareError(f"apt-get update (private lists) failed:\n{done.stdout}")

    def version(self, package: str, suite: str) -> str | None:
        done = self._run("apt-cache", "show", f"{package}/{suite}")
        found = re.search(r"^Version: (\S+)", done.stdout, re.M) if not done.returncode else None
        return found.group(1) if found else None

    def download(self, dest: Path, *specs: str) -> list[Path]:
        done = self._run("apt-get", "-q", "download", *specs, cwd=dest)
        if done.returncode:
            raise PrepareError(f"apt-get download {' '.join(specs)} failed:\n{done.stdout}")
        return sorted(dest.glob("*.deb"))


# --- host tools ------------------------------------------------------------------------------

def _apt_install(package: str, log: Callable[[str], None]) -> bool:
    """Install a Debian package on the host with the system's apt (root only)."""
    if os.geteuid() != 0 or not shutil.which("apt-get"):
        return False
    log(f"installing {package} on the host (apt-get install -y {package})")
    done = subprocess.run(["apt-get", "install", "-y", "-q", package],
                          env={**os.environ, "DEBIAN_FRONTEND": "noninteractive"},
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if done.returncode:
        log(f"apt-get install {package} failed:\n{done.stdout}")
    return done.returncode == 0


def find_patchelf(log: Callable[[str], None]) -> str:
    """patchelf from PATH, beside this Python (pip's wheel), or installed with apt."""
    beside = Path(sys.executable).parent / "patchelf"
    found = shutil.which("patchelf") or (str(beside) if beside.is_file() else None)
    if not found and _apt_install("patchelf", log):
        found = shutil.which("patchelf")
    if not found:
        raise PrepareError("patchelf not found: `apt-get install patchelf` or "
                           "`pip install patchelf` into the Python running tools/vcan")
    return found


def ensure_can_utils(log: Callable[[str], None]) -> bool:
    """Debian's can-utils (candump, cansend, canplayer) on the host; the guest sees them."""
    if shutil.which("candump"):
        return True
    if _apt_install("can-utils", log) and shutil.which("candump"):
        return True
    log("can-utils is not installed (needs root: apt-get install can-utils); "
        "the can-utils tests will skip")
    return False


# --- building the kernel ---------------------------------------------------------------------

def _unpack(debs: list[Path], into: Path) -> None:
    for deb in debs:
        subprocess.run(["dpkg-deb", "-x", str(deb), str(into)], check=True)


def _install_kernel(unpacked: Path, dest: Path, patchelf: str, package: str) -> UmlKernel:
    """Copy linux.uml, its glibc and the CAN modules to ``dest``; point the binary at that glibc."""
    libdir = unpacked / "usr/lib/x86_64-linux-gnu"
    if not (libdir / "ld-linux-x86-64.so.2").exists():
        libdir = unpacked / "lib/x86_64-linux-gnu"  # older libc6 layout
    releases = sorted((unpacked / "usr/lib/uml/modules").iterdir())
    if len(releases) != 1:
        raise PrepareError(f"expected one modules directory in {package}, found {releases}")
    release = releases[0].name
    shutil.rmtree(dest, ignore_errors=True)
    (dest / "modules").mkdir(parents=True)
    shutil.copytree(libdir, dest / "lib", symlinks=True)
    binary = dest / "linux.uml"
    shutil.copy2(unpacked / "usr/bin/linux.uml", binary)
    lib = dest / "lib"
    subprocess.run([patchelf, "--set-interpreter", str(lib / "ld-linux-x86-64.so.2"),
                    "--set-rpath", str(lib), str(binary)], check=True)
    modules = []
    for rel in MODULES:
        source = releases[0] / rel
        if not source.is_file():
            raise PrepareError(f"{package} has no {rel}: its kernel lacks CAN support")
        modules.append(dest / "modules" / source.name)
        shutil.copy2(source, modules[-1])
    return UmlKernel(binary, tuple(modules), release, package)


def prepare(boots: Callable[[UmlKernel], str | None],
            log: Callable[[str], None] = lambda line: print(f"tools/vcan: {line}",
                                                            file=sys.stderr),
            cache: Path | None = None) -> UmlKernel:
    """The cached kernel, or download and build one whose guest ``boots`` (None = it booted;
    otherwise the reason it did not). Safe to run concurrently (a lock file serialises it)."""
    cache = cache or cache_dir()
    cache.mkdir(parents=True, exist_ok=True)
    with open(cache / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        kernel = cached_kernel(cache)
        if kernel:
            return kernel
        patchelf = find_patchelf(log)
        mirror, keyring = debian_mirror()
        log(f"preparing a user-mode Linux kernel with SocketCAN from {mirror} into {cache}")
        apt = PrivateApt(cache / "apt", mirror, keyring)
        apt.update()
        failures, tried = [], set()
        for suite in SUITES:
            version = apt.version("user-mode-linux", suite)
            if version is None or version in tried:
                continue
            tried.add(version)
            package = f"user-mode-linux {version} ({suite})"
            with tempfile.TemporaryDirectory(dir=cache) as work:
                debs_dir, unpacked = Path(work, "debs"), Path(work, "root")
                debs_dir.mkdir()
                debs = apt.download(debs_dir, f"user-mode-linux/{suite}", f"libc6/{suite}")
                _unpack(debs, unpacked)
                kernel = _install_kernel(unpacked, cache / f"{suite}-{version}", patchelf,
                                         package)
            problem = boots(kernel)
            if problem is None:
                (cache / "kernel.json").write_text(kernel.to_json())
                shutil.rmtree(cache / "apt", ignore_errors=True)  # the lists are 40+ MB
                log(f"ready: {package}, guest kernel {kernel.release}")
                return kernel
            failures.append(f"{package}: {problem}")
            shutil.rmtree(kernel.binary.parent, ignore_errors=True)
        raise PrepareError("no user-mode-linux package in " + "/".join(SUITES)
                           + " boots here:\n" + ("\n".join(failures) or "none found"))
