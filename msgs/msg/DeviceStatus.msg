# Health of a spinwave_device node, published periodically.
std_msgs/Header header
# Device backend: response or llg.
string backend
uint32 contacts
float64 slot_duration
# Steps processed and published.
uint64 processed
# Messages rejected, in total and by reason.
uint64 rejected
uint64 rejected_length
uint64 rejected_non_finite
uint64 rejected_order
uint64 rejected_contacts
uint64 rejected_slot_duration
# Samples over max_message_bytes (refused before reassembly) and samples that do not decode.
uint64 rejected_oversize
uint64 rejected_undecodable
# Steps missing between accepted messages (a jump from n to n + k counts k - 1).
uint64 gaps
# Reason of the last rejection (empty if none).
string last_rejection
# Last accepted step (meaningless while processed == 0).
uint64 last_step
# Messages received but not yet processed.
uint32 queue_depth
# Simulated seconds per wall second over the last status period.
float64 real_time_factor
# Wall time from a waveform's header stamp to its readout being published, s (last and max).
float64 lag
float64 max_lag
