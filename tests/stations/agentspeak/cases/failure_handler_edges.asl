// Two cases where Jason 3's findEventForFailure would post a failure plan's event again (and
// loop while it keeps failing); here the intention is dropped with a warning instead
!a.
!b.
+!a <- .fail.
-!a <- .print("a handler"); .fail.   // a is the bottom goal: nothing below a can handle it
+!b <- !c; .print("not printed").
+!c <- .fail.
-!c <- .print("c handler"); !d.      // d fails inside c's failure plan and has no -!d plan
+!d <- .fail.
-!b <- .print("not printed either").
