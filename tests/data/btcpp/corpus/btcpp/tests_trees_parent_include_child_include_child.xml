<root BTCPP_format="4" main_tree_to_execute = "ParentIncludeChildIncludeChild">
  <include path="child/child_include_child.xml" />

  <BehaviorTree ID="ParentIncludeChildIncludeChild">
    <Sequence>
      <SubTree ID="ChildIncludeChild" />
      <AlwaysSuccess />
    </Sequence>
  </BehaviorTree>
</root>
