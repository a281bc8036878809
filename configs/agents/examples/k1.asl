// An arm of the examples: asks the rack for a free gripper of a kind, moves there and locks it.
at(k1, home).
free(k1).

// Action-rules (paper §2): a precondition and a body of effects applied STRIPS-style.
action move(R, To) : at(R, From) & From \== To <- -at(R, From); +at(R, To).
action lock(R, G) : at(R, G) & free(R) <- -free(R); +att(R, G).

!equip(pneumatic).
!equip(vacuum).

+!equip(Kind)
   <- .send(rack, askOne, free_gripper(Kind, G), Answer);
      !take(Answer).

+!take(free_gripper(Kind, G))
   <- .send(rack, achieve, lend(G));
      move(k1, G);
      lock(k1, G);
      ?att(k1, G);
      .print("locked ", G, " (", Kind, ")").
+!take(false)
   <- .fail(error(no_gripper)).

-!equip(Kind)[error(Id)]
   <- .print("cannot equip a ", Kind, " gripper: ", Id).
