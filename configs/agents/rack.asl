// rack, the tool rack (station rack): six slots, each with an occupancy sensor (slotNOccupied).
// Which tool rests where, as configured at start (configs/cell.toml): gr1..gr4 in slots 1-4.
gripper(gr1, two_finger).
gripper(gr2, two_finger).
gripper(gr3, pneumatic).
gripper(gr4, pneumatic).
inSlot(gr1, slot1).
inSlot(gr2, slot2).
inSlot(gr3, slot3).
inSlot(gr4, slot4).

// a slot is free when its sensor says so: askOne freeSlot(S), freeGripper(Kind, G)
freeSlot(slot1) :- not slot1Occupied.
freeSlot(slot2) :- not slot2Occupied.
freeSlot(slot3) :- not slot3Occupied.
freeSlot(slot4) :- not slot4Occupied.
freeSlot(slot5) :- not slot5Occupied.
freeSlot(slot6) :- not slot6Occupied.
freeGripper(Kind, G) :- gripper(G, Kind) & inSlot(G, _).

+slot5Occupied[source(percept)] <- .print("something arrived in slot5").
+slot6Occupied[source(percept)] <- .print("something arrived in slot6").
