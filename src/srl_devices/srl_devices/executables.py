"""Console-script targets (setup.py): light, so a Ctrl-C during the imports exits 0."""

from srl_common.entry import DeferredMain

extra_finger_bridge = DeferredMain('srl_devices.robot_bridges', 'extra_finger_main')
planar_xra_bridge = DeferredMain('srl_devices.robot_bridges', 'planar_xra_main')
vipro_bridge = DeferredMain('srl_devices.feedback_bridges', 'vipro_main')
haptic_display_bridge = DeferredMain('srl_devices.feedback_bridges', 'haptic_display_main')
lsl_inlet = DeferredMain('srl_devices.lsl_inlet_node')
device_emulator = DeferredMain('srl_devices.emulator')
