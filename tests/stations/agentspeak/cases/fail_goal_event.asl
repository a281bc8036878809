// .fail_goal on a goal still waiting in the event queue turns its +!g into -!g (Jason's
// dropInEvent); the atomic plan keeps the +!x and +!y events from being selected meanwhile
!start.
@s[atomic] +!start <- !!x; !!y; .fail_goal(x); .fail_goal(y); .print("after").
+!x <- .print("not printed").
-!x <- .print("x failed").
+!y <- .print("not printed").
