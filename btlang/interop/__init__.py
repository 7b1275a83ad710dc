"""Files other tools read and write: BehaviorTree.CPP v4 XML (export and import)."""
