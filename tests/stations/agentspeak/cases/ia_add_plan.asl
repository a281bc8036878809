// .add_plan: a plan term, a string, a list of them; begin puts the plan first; a plan term takes
// the values of the plan's variables; the same plan twice is one plan. Expected output: Jason 3.3.2's
!start.
+!start <-
    .add_plan({ +b : true <- .print(b_plan) });
    +b;
    .add_plan("+c : true <- .print(c_plan).");
    +c;
    .add_plan({ +!d : true <- .print(d1) }, rafa);
    !d;
    .add_plan({ +!d : true <- .print(d2) }, rafa, begin);
    !d;
    .add_plan([{+!e <- .print(e_plan)}, "+f : true <- .print(\"f_plan\")."], rafa);
    !e;
    +f;
    V = 42;
    .add_plan({ +!v(X) <- .print(v, V, X) });
    !v(1);
    .add_plan({ +!w <- .print(w1) });
    .add_plan({ +!w <- .print(w2) });
    .add_plan({ +!w <- .print(w1) }, other, begin);
    !w;
    .add_plan({ @[atomic] +!at <- .print(at1); .print(at2) });
    !!at; !!other.
+!other <- .print(o1); .print(o2).
