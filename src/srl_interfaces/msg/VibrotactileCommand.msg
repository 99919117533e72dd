# Duty cycles for a vibrotactile feedback board (ViPro, seed 001 chapter 7).
#
# Motors come in pairs that each encode one quantity: motor A for positive values, motor B
# for negative ones. The mean voltage applied to a motor is V = (duty_cycle) * supply_voltage
# (eq. 7.1 with duty_cycle = delta / T).

std_msgs/Header header

string[] motor_ids        # e.g. "1A", "1B", "2A", "2B"
float64[] duty_cycles     # fraction of the PWM period in [0, 1], one per motor id

float64 pwm_period        # s, T (1e-3 in the seed)
float64 supply_voltage    # V, V_A (3.6 in the seed)

# true while a catch trial plays a non-informative pattern instead of the encoding.
bool catch_trial
