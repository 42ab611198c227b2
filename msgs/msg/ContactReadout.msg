# Magnetisation averaged over each contact at the end of every slot of one input step.
std_msgs/Header header
# Input step index n of the CurrentWaveform this answers.
uint64 step
# Simulated device time at the end of the step, s.
float64 sim_time
# Number of contacts Np.
uint32 contacts
# Components of m, row-major [slot][contact]: slots * contacts values each.
float64[] m_x
float64[] m_y
float64[] m_z
