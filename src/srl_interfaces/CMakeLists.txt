cmake_minimum_required(VERSION 3.8)
project(srl_interfaces)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)

set(msg_files
  "msg/BreathingState.msg"
  "msg/CalibrationPhase.msg"
  "msg/CommandMuxStatus.msg"
  "msg/ContactEvent.msg"
  "msg/GazeRay.msg"
  "msg/GazeSelection.msg"
  "msg/GazeTarget.msg"
  "msg/GazeTargetArray.msg"
  "msg/HapticDisplayCommand.msg"
  "msg/SampleBlock.msg"
  "msg/SrlCommand.msg"
  "msg/VibrationEvent.msg"
  "msg/VibrotactileCommand.msg"
)

set(srv_files
  "srv/ComputeCalibration.srv"
  "srv/LoadCalibration.srv"
  "srv/StartCalibration.srv"
  "srv/StopCalibration.srv"
)

rosidl_generate_interfaces(${PROJECT_NAME}
  ${msg_files}
  ${srv_files}
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
