# Progress of a recorder node, published periodically and once when the file is closed.
std_msgs/Header header
# The MCAP file being written.
string path
# Topics recorded (fully qualified) and messages written per topic, same order.
string[] topics
uint64[] counts
# Messages and bytes written so far, complete chunks on disk.
uint64 messages
uint64 bytes
uint64 chunks
# Flow control: a source may publish input steps below this one (credit).
uint64 accept_until
# True once every recorded data topic has a matched publisher.
bool ready
# True once the file has been closed (summary written).
bool closed
