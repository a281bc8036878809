// .print joins its arguments without separators; strings lose their quotes
!start.
+!start <-
    .print("hello ", world, " ", 2.0, " ", 2.5, " ", -3, " ", 10/4, " ", 10/5);
    .print([1, "two", three, f(x, "y")], " ", p(1)[a, source(bob)]);
    .print("no args:");
    .print;
    .print(~fine, " ", "quote\"d", " ", 1e3, " ", 7 div 2, " ", -7 div 2, " ", 7 mod 3, " ", 2 ** 10).
