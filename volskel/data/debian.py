"""Debian packages as dataset sources: find or fetch a .deb, and take files out of it."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

from ..errors import InputError


def package_deb(cache: Path, package: str, size: str, deb: Path | None = None) -> Path:
    """``deb`` if given, else the newest ``<package>_*.deb`` in ``cache``, else one fetched there
    with ``apt-get download`` (``size`` is said while it downloads)."""
    if deb is not None:
        if not deb.is_file():
            raise InputError(f"no such file: {deb}")
        return deb
    cache.mkdir(parents=True, exist_ok=True)
    debs = sorted(cache.glob(f"{package}_*.deb"))
    if not debs:
        if shutil.which("apt-get") is None:
            raise InputError(f"{package} is not in the cache and apt-get is not available: pass --deb {package}_*.deb")
        print(f"fetching Debian package {package} ({size}) ...")
        r = subprocess.run(["apt-get", "download", package], cwd=cache, capture_output=True, text=True)
        debs = sorted(cache.glob(f"{package}_*.deb"))
        if r.returncode or not debs:
            raise InputError(f"apt-get download {package} failed: {(r.stderr or r.stdout).strip().splitlines()[-1:]}")
    return debs[-1]


def untar_deb(deb: Path, tar_args: list[str], stdout=None) -> int:
    """Run ``tar -x TAR_ARGS`` on the files of ``deb`` (piped from ``dpkg-deb --fsys-tarfile``,
    tar's output to ``stdout``); returns tar's exit status (not 0: a member is missing). Raises
    InputError when ``deb`` is not a Debian package."""
    if shutil.which("dpkg-deb") is None:
        raise InputError("dpkg-deb is needed to open the .deb")
    tar = subprocess.Popen(["tar", "-x", *tar_args], stdin=subprocess.PIPE, stdout=stdout, stderr=subprocess.DEVNULL)
    dpkg = subprocess.run(["dpkg-deb", "--fsys-tarfile", str(deb)], stdout=tar.stdin, stderr=subprocess.PIPE, text=True)
    tar.stdin.close()
    status = tar.wait()
    if dpkg.returncode:
        why = (dpkg.stderr.strip().splitlines() or ["dpkg-deb failed"])[-1].removeprefix("dpkg-deb: error: ")
        raise InputError(f"cannot open {deb.name}: {why}")
    return status


def cached_member(cache: Path, package: str, size: str, member: str, deb: Path | None = None) -> Path:
    """The file ``member`` of Debian package ``package`` (``./usr/share/...``), kept in ``cache``
    under its own name: there already, else taken out of ``deb`` or of a .deb fetched into
    ``cache`` (:func:`package_deb`; ``size`` is said while it downloads). A failed take leaves
    nothing behind."""
    cache.mkdir(parents=True, exist_ok=True)
    target = cache / Path(member).name
    if target.is_file():
        return target
    deb = package_deb(cache, package, size, deb)
    print(f"taking {target.name} out of {deb.name} ...")
    tmp = target.with_name(target.name + ".tmp")
    try:
        with open(tmp, "wb") as out:
            if untar_deb(deb, [member, "-O"], stdout=out) or tmp.stat().st_size == 0:
                raise InputError(f"{deb.name} does not contain {member}")
        tmp.rename(target)
    finally:
        tmp.unlink(missing_ok=True)
    return target
