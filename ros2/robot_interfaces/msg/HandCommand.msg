# ``/control/hand/*``: any subset of the six joints in any order (names with or without the space, any case); an empty ``name`` means the six joints in feedback order (the document's default); ``mode`` 0 position ``value`` in [0, 100] %, 1 velocity in [-100, 100] %, 2 current in [-100, 100] %; one value per name.
std_msgs/Header header
string[] name
uint8 mode
float64[] value
