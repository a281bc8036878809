// .fail_goal as Jason: -!a is the argument alone (no error annotations); with no -!a plan the
// search goes down the intention, so -!start handles it and the intention ends there
!start.
!other.
!third.
+!start <- !a; .print("not printed").
+!a <- .wait(50); .print("not printed").
-!start <- .print("start handler").
+!other <- .wait(10); .fail_goal(a); .print("other done").
+!third <- !b(1); .print("after b").
+!b(X) <- .wait(20); .print("not printed").
-!b(X)[error(E)] <- .print("has an error annotation: not applicable").
-!b(X)[A|T] <- .print("no annotation: not applicable").
-!b(X) <- .print("b failed ", X).
+!fail_b <- .fail_goal(b(_)).
+!t <- .wait(15); !fail_b.
!t.
