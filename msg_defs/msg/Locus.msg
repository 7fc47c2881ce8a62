# Where the line through the joint centre along a force meets the glenoid fossa sphere.
# Coordinates in the glenoid frame (X anterior, Y superior), metres.
bool valid          # false when the force is zero or not compressive (points away from the fossa)
float64 anterior    # m, X coordinate of the intersection, positive anterior
float64 superior    # m, Y coordinate of the intersection, positive superior
