"""Perception: turning camera frames into what the mission needs.

Object detection lives in :mod:`.detector` (YOLOv8 ONNX on onnxruntime, numpy
and OpenCV around it); model export and checks for the CLI in
:mod:`.model_tools`. Nothing is imported here, so that importing one part
(say, the result types) does not load onnxruntime.
"""
