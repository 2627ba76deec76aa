"""The one line NI's examples need to reach a remote device: nidaqmx's gRPC session options
for the server named on the command line (``python SCRIPT.py HOST:PORT``)."""

import sys

import grpc
from nidaqmx.grpc_session_options import GrpcSessionOptions

options = GrpcSessionOptions(grpc.insecure_channel(sys.argv[1]), "")
