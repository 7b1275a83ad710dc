<root BTCPP_format="4" main_tree_to_execute = "ParentIncludeChild">
  <include path="child/child_no_include.xml" />

  <BehaviorTree ID="ParentIncludeChild">
    <Sequence>
      <SubTree ID="ChildNoInclude" />
      <AlwaysSuccess />
    </Sequence>
  </BehaviorTree>
</root>
