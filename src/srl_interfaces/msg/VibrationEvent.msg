# One vibration pulse of the haptic display's coin motors (seed 002).
uint8 MOTOR_LEFT=0
uint8 MOTOR_RIGHT=1
uint8 motor

float64 intensity              # in [0, 1] of the motor's full drive
builtin_interfaces/Time start  # when the pulse starts
float64 duration               # s (0.25 in the seed)
