<root BTCPP_format="4" main_tree_to_execute = "ChildIncludeParent">
  <include path="../parent_no_include.xml" />

  <BehaviorTree ID="ChildIncludeParent">
    <Sequence>
      <SubTree ID="ParentNoInclude" />
      <AlwaysSuccess />
    </Sequence>
  </BehaviorTree>
</root>
