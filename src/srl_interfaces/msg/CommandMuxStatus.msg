# State of the per-DoF-group command mux (sim_robots command_mux).
#
# The mux merges several HMI commands into one SrlCommand: each DoF group takes its DoFs from
# the highest-priority input whose command is fresh (within that input's timeout). A group
# with no fresh input is held (its DoFs are published as zero velocity).

# stamp: node time of the merge this status describes.
std_msgs/Header header

# One entry per DoF group, in the order of the mux's configuration.
string[] group_names
string[] selected_inputs    # input selected for each group; empty string: none (group held)

# One entry per configured input.
string[] input_names
bool[] input_fresh          # a valid command arrived within the input's timeout
int32[] input_priorities

# true while the lock input is set: inputs with a priority below lock_priority are ignored.
bool locked
int32 lock_priority
