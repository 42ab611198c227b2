# One sample of a (possibly multivariate) signal: the input U_n, a target Y_n or a prediction.
std_msgs/Header header
# Step index n.
uint64 step
float64[] values
