# A block of crank-angle and cylinder-pressure samples, as a combustion analyser delivers
# them (per cycle, or per block of crank angle): one stamp, angle and pressure per sample.
# skirt_node takes a block sample by sample, exactly as it takes the same samples on
# /engine/crank_angle and /engine/cylinder_pressure; at high speed one message per block
# costs far less than two messages per sample.
# header.stamp: the stamp of the block's last sample.
std_msgs/Header header
# Engine speed [rpm] over the block; <= 0 means unknown, the receiver derives it from the
# angle rate.
float64 speed_rpm
# Stamp of each sample [ns since the epoch, on the clock of header.stamp].
int64[] stamp_ns
# Crank angle of each sample [deg] in [0, 720); 0 = TDC at the start of intake.
float64[] crank_angle_deg
# Absolute cylinder pressure of each sample [Pa].
float64[] cylinder_pressure_pa
