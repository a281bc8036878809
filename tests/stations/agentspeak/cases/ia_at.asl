// .at posts an event (a new intention) that much later; units ms (the default) and s here.
// Expected output: Jason 3.3.2's
!start.
+!start <-
    .at("now +300", {+!g(third)});
    .at("now +100 ms", {+!g(first)});
    .at("now +200 milliseconds", {+!g(second)});
    .at("now +1 s", {+b(fourth)});
    .print(scheduled);
    .wait(1500);
    .print(waited).
+!g(X) <- .print(goal, X).
+b(X) <- .print(belief, X).
