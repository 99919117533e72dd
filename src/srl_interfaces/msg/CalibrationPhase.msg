# Marks a segment of a calibration session, live and in recorded bags.
#
# A calibration recording is the sensor topics plus these markers; a decoder (live or
# offline) rebuilds its calibration from the samples between matching BEGIN and END.

# stamp: when the phase begins or ends (sensor time base).
std_msgs/Header header

# Which HMI the phase belongs to (SrlCommand SOURCE_* values).
string hmi

# What the user does during the phase.
string PHASE_BASELINE=baseline        # normal breathing for thresholds / rest reference
string PHASE_REST=rest                # relaxed, no voluntary activity (EMG)
string PHASE_POINT=point              # IKNS: hold the hand at point `index`, explore the null space
string PHASE_DOF_POSITIVE=dof_positive  # EMG: hold DoF `index` at its positive extreme
string PHASE_DOF_NEGATIVE=dof_negative  # EMG: hold DoF `index` at its negative extreme
string PHASE_MAX_DORSIFLEXION=max_dorsiflexion  # EKNS: maximal foot dorsiflexion
string phase

uint32 index         # calibration point (IKNS) or DoF (EMG); 0 when unused
uint32 repetition    # repetition of the phase, from 0

uint8 EVENT_BEGIN=0
uint8 EVENT_END=1
uint8 event
