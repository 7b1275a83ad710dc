"""Other behavior-tree tools: BehaviorTree.CPP v4 XML both ways (:mod:`.btcpp_xml` export,
:mod:`.btcpp_import` import), and btlang trees ticked by BehaviorTree.CPP and py_trees
(:mod:`.runtime`). Imports the language, the regions and the simulator."""
