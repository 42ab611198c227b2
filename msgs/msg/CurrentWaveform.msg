# Drive currents of one input step: the masked input held for `slots` slots of
# `slot_duration` seconds, one current density per contact and slot.
std_msgs/Header header
# Input step index n; consecutive messages carry n, n + 1, ...
uint64 step
# Reset the device to its relaxed state before this step (a new episode starts here).
bool reset
# Slot duration theta, s.
float64 slot_duration
# Number of contacts Np.
uint32 contacts
# Current density, A/m^2, row-major [slot][contact]: slots * contacts values.
float64[] current_density
