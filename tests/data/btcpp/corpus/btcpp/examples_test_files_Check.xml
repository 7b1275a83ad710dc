<root>

    <BehaviorTree ID="CheckStatus">
        <SequenceWithMemory>
            <Action ID="CheckBattery"/>
            <Action ID="CheckTemperature"/>
        </SequenceWithMemory>
    </BehaviorTree>

</root>
