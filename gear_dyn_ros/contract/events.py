"""Event kind and channel codes: what the uint8 ``kind`` and ``channel`` fields of ``~/events``
mean, in the kernel that writes them, the recorder and every reader.

The kernel (``model/kernel.py``) and the shaft tracker (``model/shafts.py``) write these
codes; ``recording/reader.py`` turns them back into names.  One definition, so a new kind
cannot be added on one side only.
"""

# Mesh (channel 0): crossings of D = +b and D = -b.
DRIVE_CONTACT_LOSS = 0      # D falls through +b: drive-side teeth separate
DRIVE_IMPACT = 1            # D rises through +b: drive-side re-contact (tooth impact)
BACK_IMPACT = 2             # D falls through -b: back-side impact
BACK_RELEASE = 3            # D rises through -b: back-side contact ends
# Bearings (channels 1..6 = pinion x, y, z, gear x, y, z).
BEARING_CONTACT = 4         # |X| grows through its clearance
BEARING_RELEASE = 5         # |X| shrinks back into its clearance
# Not contacts: one pulse per revolution of each shaft (channel 0).
PINION_TACHO = 6
GEAR_TACHO = 7
TACHO_KINDS = (PINION_TACHO, GEAR_TACHO)

KIND_NAMES = {
    DRIVE_CONTACT_LOSS: 'drive_contact_loss',
    DRIVE_IMPACT: 'drive_impact',
    BACK_IMPACT: 'back_impact',
    BACK_RELEASE: 'back_release',
    BEARING_CONTACT: 'bearing_contact',
    BEARING_RELEASE: 'bearing_release',
    PINION_TACHO: 'pinion_tacho',
    GEAR_TACHO: 'gear_tacho',
}
# The model's clearance channels: the mesh, then the six bearing axes (also the joint names
# of the lossless block).
CHANNEL_NAMES = ('mesh', 'pinion_x', 'pinion_y', 'pinion_z', 'gear_x', 'gear_y', 'gear_z')
