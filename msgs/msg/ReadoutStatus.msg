# Progress of a reservoir_readout node, published periodically and once when done.
std_msgs/Header header
# Current mode: auto (the configured schedule), train, predict or closed_loop.
string mode
# Input samples received, steps encoded (currents published) and device readouts received.
uint64 signals
uint64 encoded
uint64 received
# Flow control: a source may publish input steps below this one (credit).
uint64 accept_until
# Rows used for training, predictions published.
uint64 trained
uint64 predicted
# Messages rejected (wrong length, non-finite, order, contacts) and steps missing.
uint64 rejected
uint64 gaps
string last_rejection
# Score of the finished run: test NRMSE (narma10) or valid prediction time in Lyapunov
# times (closed loop); NaN until known.
float64 nrmse
float64 vpt
# True once the configured schedule has finished.
bool done
