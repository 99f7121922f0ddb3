# Command one joint (unit set by its operating mode).
string name
float32 cmd
