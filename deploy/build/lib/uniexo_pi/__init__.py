"""uniexo-pi: the hip-exoskeleton runtime on the Raspberry Pi 5.

Three LPMS-B2 IMUs (LpBus over BLE) -> hip kinematics -> One Euro filter -> 300 ms window ->
ONNX controller run once per leg -> tau_max*clip -> safety chain -> 6 Hz low-pass -> two RMD-X
motors over CAN, logged at 100 Hz. Everything it needs comes from an exported bundle
(ONNX + sidecar JSON + manifest); it imports nothing from the training code.
"""

__version__ = "0.1.0"
