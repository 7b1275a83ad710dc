<root BTCPP_format="4" main_tree_to_execute = "ParentIncludeChildIncludeParent">
  <include path="child/child_include_parent.xml" />

  <BehaviorTree ID="ParentIncludeChildIncludeParent">
    <Sequence>
      <SubTree ID="ChildIncludeParent" />
      <AlwaysSuccess />
    </Sequence>
  </BehaviorTree>
</root>
