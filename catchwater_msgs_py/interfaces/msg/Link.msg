# A link between two connectors of two placed parts (stored once, part_a < part_b).
# Connector indices index the part type's canonical link table.
uint32 part_a
uint8 connector_a
uint32 part_b
uint8 connector_b
