# Crank angle of the engine, as sampled by the bench encoder or a virtual engine.
std_msgs/Header header
# Crank angle [deg] in [0, 720); 0 = TDC at the start of intake, 360 = firing TDC.
float64 angle_deg
# Engine speed [rpm]; <= 0 means unknown, the receiver derives it from the angle rate.
float64 speed_rpm
# Engine cycle counter (one cycle = 720 deg), as counted by the producer.
uint32 cycle
