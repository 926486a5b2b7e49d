"""The robot gateway's wire format: ``gateway.proto`` and its generated modules (see ``compile.py`` for why they
are committed)."""

from wildwalk.distributed.gateway import gateway_pb2, gateway_pb2_grpc

__all__ = ["gateway_pb2", "gateway_pb2_grpc"]
