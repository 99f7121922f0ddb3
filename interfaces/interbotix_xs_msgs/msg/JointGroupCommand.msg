# Command a group of joints: one value per joint in the group's order (unit set by the operating mode).
string name
float32[] cmd
