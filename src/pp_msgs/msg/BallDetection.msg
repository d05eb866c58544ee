# One camera's ball detection for one frame; published for every frame, found or not.
#
# pp_msgs message contract v2 (docs/MESSAGES.md: every field, the migration from v1).
# A field that may be unset has a flag that says so (here `found`); no NaN or zero value
# stands for "not given".
#
# header.stamp is the exposure time of the frame (middle of the exposure).
# header.frame_id is the camera's optical frame (REP 103: z forward, x right, y down),
# the same frame_id the camera rig YAML gives the camera.
std_msgs/Header header

# Index of the frame in the camera's stream (counts up from 0 per camera process).
uint64 frame_index

# True when a ball was found in this frame: u, v, radius and score are then valid (all
# zero otherwise).
bool found

# Centre of the ball in the raw (distorted) image [px], subpixel, origin at the
# centre of the top-left pixel, u to the right, v down.
float64 u
float64 v

# Apparent radius of the ball [px].
float64 radius

# Detection confidence in [0, 1] (colour, size and circularity agreement).
float32 score

# True when the detection came from the ROI tracker, false for a full-frame search.
bool tracked

# Compute time of this message [s]: the detector's time on this frame (wall clock, from
# the frame in hand to the detection; 0 when no detector ran). The same field, name and
# type in every pp_msgs message that carries one.
float64 processing_time
