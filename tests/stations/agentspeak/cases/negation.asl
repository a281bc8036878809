// strong negation ~p is a belief of its own; not is negation as failure
~raining.
sunny.
!start.
+!start <-
    if (~raining) { .print("~raining holds") };
    if (not raining) { .print("not raining holds") };
    if (not ~sunny) { .print("not ~sunny holds") };
    +~cold; ?~cold; .print("~cold added");
    -~raining;
    if (not ~raining) { .print("~raining removed") }.
+~cold <- .print("event +~cold").
