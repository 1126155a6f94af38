"""Regenerate the protobuf Python modules of ``uavoran/wire`` from ``proto/uavoran/v1``.

The one command (run from the repository root, needs the ``[dev]`` extra for grpcio-tools)::

    python -m uavoran.wire.generate            # rewrite uavoran/wire/*_pb2.py and *_pb2.pyi
    python -m uavoran.wire.generate --check    # exit status 1 if the committed files differ

protoc names the module of ``uavoran/v1/x.proto`` ``uavoran.v1.x_pb2``; the modules live flat
in ``uavoran.wire`` instead, so the cross-file imports are rewritten to ``uavoran.wire``. The
type stubs get a header that keeps ruff's linter and formatter off them.
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
from pathlib import Path

WIRE_DIR = Path(__file__).resolve().parent
PROTO_ROOT = WIRE_DIR.parents[1] / "proto"
PROTO_PACKAGE_DIR = Path("uavoran") / "v1"
_IMPORT = re.compile(r"^from uavoran\.v1 import ", re.MULTILINE)
_STUB_HEADER = "# ruff: noqa\n# fmt: off\n"


def proto_files(proto_root: Path = PROTO_ROOT) -> list[Path]:
    """The ``.proto`` files of package ``uavoran.v1``, sorted, relative to ``proto_root``."""
    return sorted(
        p.relative_to(proto_root) for p in (proto_root / PROTO_PACKAGE_DIR).glob("*.proto")
    )


def render(proto_root: Path = PROTO_ROOT) -> dict[str, str]:
    """Run protoc on every ``.proto`` file; returns ``{file name: text}`` of the modules."""
    from grpc_tools import protoc  # dev dependency: imported only to generate

    with tempfile.TemporaryDirectory(prefix="uavoran-protoc-") as tmp:
        args = [
            "grpc_tools.protoc",
            f"-I{proto_root}",
            f"--python_out={tmp}",
            f"--pyi_out={tmp}",
            *(str(p) for p in proto_files(proto_root)),
        ]
        if protoc.main(args) != 0:
            raise RuntimeError(f"protoc failed on {proto_root}")
        rendered: dict[str, str] = {}
        for path in sorted((Path(tmp) / PROTO_PACKAGE_DIR).iterdir()):
            text = _IMPORT.sub("from uavoran.wire import ", path.read_text())
            if path.suffix == ".pyi":
                text = _STUB_HEADER + text
            rendered[path.name] = text
    return rendered


def committed(wire_dir: Path = WIRE_DIR) -> dict[str, str]:
    """The generated modules as they are in ``wire_dir``: ``{file name: text}``."""
    return {p.name: p.read_text() for p in sorted(wire_dir.glob("*_pb2.py*"))}


def write(rendered: dict[str, str], wire_dir: Path = WIRE_DIR) -> list[Path]:
    """Write the rendered modules into ``wire_dir``, removing stale ``*_pb2`` files."""
    for name in set(committed(wire_dir)) - set(rendered):
        (wire_dir / name).unlink()
    paths = []
    for name, text in rendered.items():
        path = wire_dir / name
        path.write_text(text)
        paths.append(path)
    return paths


def main(argv: list[str] | None = None) -> int:
    """Command line: regenerate, or with ``--check`` compare with the committed modules."""
    parser = argparse.ArgumentParser(prog="python -m uavoran.wire.generate", description=__doc__)
    parser.add_argument("--check", action="store_true", help="only compare, write nothing")
    args = parser.parse_args(argv)
    rendered = render()
    if args.check:
        stale = sorted(set(rendered.items()) ^ set(committed().items()))
        if stale:
            names = sorted({name for name, _ in stale})
            print(f"generated protobuf modules are stale: {', '.join(names)}", file=sys.stderr)
            return 1
        return 0
    for path in write(rendered):
        print(path.relative_to(Path.cwd()) if path.is_relative_to(Path.cwd()) else path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
