# Parameters of extra_finger_bridge (srl_devices; defaults). Keyed /** so the node keeps them under any
# name (-r __node:=...); all read-only at run time (the device is opened from them).
# The port is an example: point it at your udev symlink (stable across replugging).
/**:
  ros__parameters:
    port: /dev/ttyUSB0
    baud: 115200
    write_timeout: 0.05
    device_timeout: 0.5
    reconnect_period: 0.5
    poll_rate: 200.0
    command_rate: 50.0
    input_timeout: 0.2
    max_command_age: 0.5
    input: command
    command_dof: closure
