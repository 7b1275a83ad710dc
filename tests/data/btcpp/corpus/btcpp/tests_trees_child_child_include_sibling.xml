<root BTCPP_format="4" main_tree_to_execute = "ChildIncludeSibling">
  <include path="child_no_include.xml" />

  <BehaviorTree ID="ChildIncludeSibling">
    <Sequence>
      <SubTree ID="ChildNoInclude" />
      <AlwaysSuccess />
    </Sequence>
  </BehaviorTree>
</root>
