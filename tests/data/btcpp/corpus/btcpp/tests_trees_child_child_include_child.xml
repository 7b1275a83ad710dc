<root BTCPP_format="4" main_tree_to_execute = "ChildIncludeChild">
  <include path="child/child_child_no_include.xml" />

  <BehaviorTree ID="ChildIncludeChild">
    <Sequence>
      <SubTree ID="ChildChildNoInclude" />
      <AlwaysSuccess />
    </Sequence>
  </BehaviorTree>
</root>
