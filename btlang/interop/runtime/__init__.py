"""btlang trees run by other behavior-tree runtimes (BehaviorTree.CPP, py_trees), with btlang's
regions deciding each leaf's status and btlang's controllers writing u. The runtimes are optional
extras (``btlang[btcpp]``, ``btlang[py_trees]``); nothing here imports them until asked."""
