# Flow through one part, volumes in cubic metres, rates in m^3/s.
uint32 part_id
# Total flow entering the part (from linked parts and its transducer).
float64 inflow
# Flow leaving through each connector (indexed like the part's link table); 0 for inflow connectors.
float64[] outflow
# How full the part is, 0 (dry) to 1 (full, backing up).
float64 fill
# For a catcher: rate counted at its transducer.
float64 transducer_rate
# Flow re-emitted as particles (open connectors and catcher-rim overflow).
float64 emission_rate
