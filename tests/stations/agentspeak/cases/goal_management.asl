!start.
+!start <-
    !!long; !!other; !!third; .wait(10);
    if (.intend(long)) { .print("intends long") };
    if (.desire(other)) { .print("desires other") };
    .succeed_goal(long);
    .drop_intention(other);
    .fail_goal(third);
    .wait(10);
    if (not .intend(long) & not .intend(other)) { .print("long and other gone") };
    !!dropped; .drop_desire(dropped);
    .wait(10);
    .print("end").
+!long <- .print("long starts"); .wait(1000); .print("long never ends").
+!other <- .print("other starts"); .wait(1000); .print("other never ends").
+!third <- .print("third starts"); .wait(1000); .print("third never ends").
-!third[error(E)] <- .print("third failed: ", E).
+!dropped <- .print("never runs").
