# One frame of an open stream. ``request_id`` is the result of the Start*Streaming goal; ``position`` holds joint angles (the group's count) or arm poses (7 or 14); ``streaming_finished`` ends the stream with this frame. Whether the length fits the open stream is checked by the controller, which knows the stream.
uint64 request_id
bool streaming_finished
float32[] position
