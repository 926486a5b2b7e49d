"""Regenerate ``gateway_pb2.py`` and ``gateway_pb2_grpc.py`` from ``gateway.proto`` with grpcio-tools.

Why the generated modules are committed rather than built at install time: the package builds with plain
setuptools (no build hook), a robot's computer needs only grpcio and protobuf at run time, and a reviewer sees the
wire format change in the diff. A test (``tests/distributed/test_proto.py``) regenerates them into a temporary
directory and fails if the committed files differ, so the two cannot drift apart.
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
PROTO = HERE / "gateway.proto"


def compile_proto(out_dir: Path = HERE) -> list[Path]:
    """Run protoc (grpcio-tools) on gateway.proto; returns the generated files."""
    import importlib.resources

    from grpc_tools import protoc

    include = str(importlib.resources.files("grpc_tools") / "_proto")
    args = ["protoc", f"-I{HERE}", f"-I{include}", f"--python_out={out_dir}", f"--grpc_python_out={out_dir}",
            str(PROTO)]
    if protoc.main(args) != 0:
        raise RuntimeError(f"protoc failed on {PROTO}")
    grpc_file = Path(out_dir) / "gateway_pb2_grpc.py"
    # protoc writes a top-level "import gateway_pb2"; make it relative so the package needs no sys.path entry.
    text = grpc_file.read_text().replace("import gateway_pb2 as", "from . import gateway_pb2 as")
    grpc_file.write_text(text)
    return [Path(out_dir) / "gateway_pb2.py", grpc_file]


if __name__ == "__main__":
    for path in compile_proto(Path(sys.argv[1]) if len(sys.argv) > 1 else HERE):
        print(path)
